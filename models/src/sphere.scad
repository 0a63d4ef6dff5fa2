// Sphere of radius 1, a smooth closed surface.
sphere(r = 1, $fn = 64);
