"""The face renderer: face points -> RGB images, offscreen (OSMesa) or in a window (GLFW)."""
