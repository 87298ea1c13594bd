"""A shot, not a frame: each frame of a shot lit with what the shot's other frames see."""
