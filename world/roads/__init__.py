"""Built-in road files (TOML) and the script that generates `public-road.toml`."""
