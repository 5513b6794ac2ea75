"""Analysis of swarm-des results and graphs: topology, convergence, plots, animation."""
