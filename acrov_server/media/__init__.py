"""The inspection's media: the camera read and recorded beside the telemetry, marks, replay frames, a test camera.

- :mod:`.frame_stamp`: a frame's number and capture time drawn in its pixels (and read back);
- :mod:`.test_camera`: ``acrov camera-test``, MJPEG over HTTP and MPEG-TS over UDP with stamped frames;
- :mod:`.camera`: the camera source read in a thread of its own (MJPEG over HTTP, or anything FFmpeg opens);
- :mod:`.video_file`: one run's video (Matroska, no re-encoding), its frame index and its subtitles;
- :mod:`.camera_recorder`: the camera recorded into whichever run is being recorded, its health;
- :mod:`.marks`: findings marked with the current frame, the telemetry and a note;
- :mod:`.video_read`: a recorded frame at a telemetry time (replay, report).
"""
