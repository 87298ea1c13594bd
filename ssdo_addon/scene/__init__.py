"""What the scene is, independent of any pass: cameras, stereo, the world's light, the view beyond the frame."""
