"""Analysis of trajectories: limit cycles, regimes, Fourier rheology, quasi-spherical theory."""
