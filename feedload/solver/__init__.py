"""The solver: the compiled kernels, the search for every minimum of a guide, its branches and folds, the certificate, and the solver's options.

It reads no files and imports no click, YAML or plotting."""
