"""LeRobot datasets of task episodes: the dataset writer (lerobot_dataset.py), the recorder that
samples a task scene's streams into it (task_recorder.py), and the same from an MCAP recording
(from_recording.py)."""
