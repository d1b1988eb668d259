"""Independent oracles for the tests: the plain-numpy kinematics and an SLSQP reference solver. Production code does not import them."""
