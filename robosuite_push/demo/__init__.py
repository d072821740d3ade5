"""Demo files (robosuite hdf5 layout plus targets) and putting a video trajectory on the table."""
