//! Reading datasets (D4RL and Minari HDF5) into the core crate's episodes.
