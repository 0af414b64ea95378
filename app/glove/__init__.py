"""Sources of human joint angles: hand-tracking keypoints, synthetic motion, recorded trajectories."""
