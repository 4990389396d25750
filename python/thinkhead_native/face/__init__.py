"""Face: rendering (OpenGL), video files, exports of the face motion for other engines."""
