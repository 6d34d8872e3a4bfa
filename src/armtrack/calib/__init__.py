"""Camera calibration: intrinsics from checkerboard views, and the camera's pose to the shoulder."""
