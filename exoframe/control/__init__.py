"""The master control law (eq. 8-16) and the pieces force-feedback strategies are built from."""
