"""Links between the master and slave stations: in-process (deterministic) or networked (Zenoh)."""
