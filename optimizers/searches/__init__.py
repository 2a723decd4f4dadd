"""The searches: the paper's hill climbers and annealing with their structure-aware mutations,
random search, and CMA-ES (pycma), each an ask/tell ``Optimizer`` registered by name."""
