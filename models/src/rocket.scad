// A CSG rocket: cylindrical body, ogive-like nose cone, four fins, a nozzle bell.
$fn = 64;
union() {
  cylinder(r = 1, h = 6);                                     // body
  translate([0, 0, 6]) cylinder(r1 = 1, r2 = 0.0, h = 2.5);  // nose cone
  translate([0, 0, -0.8]) difference() {                      // nozzle bell
    cylinder(r1 = 0.8, r2 = 0.5, h = 0.8);
    translate([0, 0, -0.01]) cylinder(r1 = 0.7, r2 = 0.3, h = 0.6);
  }
  for (a = [0, 90, 180, 270]) rotate([0, 0, a])               // fins
    hull() {
      translate([0.9, -0.06, 0]) cube([0.1, 0.12, 2]);
      translate([2.0, -0.06, -0.5]) cube([0.1, 0.12, 0.8]);
    }
}
