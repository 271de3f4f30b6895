"""Vehicle models: typed parameter sets and the MJCF built from them."""
