"""The boundary-integral layer: Stokes kernels, quadrature, single and double layer
potentials, the membrane and tension solve at one shape (lam = 1 and lam != 1), its dense
kernels and factorisations, and the stresslet (imports only from ``surface``)."""
