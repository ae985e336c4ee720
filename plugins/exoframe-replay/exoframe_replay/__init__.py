"""exoframe master device that replays the operator of an exoframe MCAP recording."""
