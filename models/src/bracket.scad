// A CAD-like angle bracket: base plate and upright with filleted outer corners,
// a fillet along the inside bend, two bolt holes in the base and one in the upright.
$fn = 48;
t = 8;        // plate thickness
w = 40;       // width (y)
l = 60;       // base length (x)
h = 50;       // upright height (z)
r = 6;        // corner fillet radius
module rounded_plate(a, b, c) {
  hull() {
    for (x = [r, a - r]) for (y = [r, b - r])
      translate([x, y, 0]) cylinder(r = r, h = c);
  }
}
difference() {
  union() {
    rounded_plate(l, w, t);                                  // base
    translate([t, 0, 0]) rotate([0, -90, 0]) rounded_plate(h, w, t);  // upright
    // inside fillet along the bend
    difference() {
      translate([t, 0, t]) cube([r, w, r]);
      translate([t + r, -1, t + r]) rotate([-90, 0, 0]) cylinder(r = r, h = w + 2);
    }
  }
  for (y = [w / 4, 3 * w / 4]) translate([l - 15, y, -1]) cylinder(d = 8, h = t + 2);
  translate([-1, w / 2, h - 15]) rotate([0, 90, 0]) cylinder(d = 10, h = t + 2);
}
