// Axis-aligned unit cube with its corner at the origin: at --resolution N with a
// power-of-two N its faces lie exactly on grid planes.
cube([1, 1, 1]);
