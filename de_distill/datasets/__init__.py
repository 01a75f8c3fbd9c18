"""LeRobot recording, re-rendering, publishing and HDF5 interop."""
