"""TEMPLATE slave-robot plugin for exoframe (an ideal kinematic 3-joint arm). Copy and adapt."""
