"""The tracker: background model, measurements and filter composed over a frame source."""
