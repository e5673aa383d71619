"""SViP, for testing only: stand-ins for the real cell's drivers, backed by the MuJoCo cell."""
