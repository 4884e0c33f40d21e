"""twin: digital twin of a mobile 3D-printing construction robot."""
