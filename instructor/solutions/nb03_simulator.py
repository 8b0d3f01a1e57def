"""Reference solution of notebook 03 (the prediction of what the paper's wind does, Section 5)."""

#: wind-push: the drag on v - w pushes the vehicle along the wind, +y_W; over the axis again it is rolled into the
#: wind, the camera's optical axis tilts toward +y_W and the pipe below appears on the image's +x side: r > 0.
WIND_PUSH = ("+y", "+")

SOLUTIONS = {"wind-push": WIND_PUSH}
