// A hollow ball: an outer sphere facing out and an inner sphere facing in, with a
// gap of 0.1 between them. Two surfaces, Euler characteristic 4.
difference() {
  sphere(r = 1, $fn = 64);
  sphere(r = 0.9, $fn = 64);
}
