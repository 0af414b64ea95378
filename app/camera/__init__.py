"""Camera hand tracking: frames of a camera or a video file -> MediaPipe Hands -> 21 world landmarks ->
the 20 human joint angles, published as a glove publishes them (`handmap camera`).

The only package that imports OpenCV (cv2) and mediapipe; `app/commands/camera.py` imports it inside
the command, so the rest of handmap runs without them (they come with `pip install 'handmap[camera]'`).
"""
