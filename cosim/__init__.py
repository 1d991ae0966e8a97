"""cosim: the co-simulation master, scenarios runner and the ``zpm`` command line."""
