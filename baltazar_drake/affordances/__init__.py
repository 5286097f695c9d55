"""The affordance engine (§5.2): variables and data, X-means discretization, BDeu structure
learning by MCMC or exact enumeration, Dirichlet parameters, exact inference and the
prediction / recognition / planning queries of Fig. 5.1. Pure numpy/scipy; no pydrake."""
