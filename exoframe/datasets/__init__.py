"""Datasets for robot learning from exoframe recordings (:mod:`exoframe.datasets.lerobot`: LeRobotDataset v3.0)."""
