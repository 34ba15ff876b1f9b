# A point in an image, in pixels (float for sub-pixel positions).
float64 x
float64 y
