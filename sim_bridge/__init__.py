"""PyBullet plant of the coursework arm."""
