// A CSG rocket: cylindrical body, conical nose, four fins, a nozzle bell.
// Parts overlap the body a little (never just touch), so the union has no internal faces.
$fn = 64;
union() {
  cylinder(r = 1, h = 6);                                        // body
  translate([0, 0, 5.95]) cylinder(r1 = 1, r2 = 0.0, h = 2.55);  // nose cone
  translate([0, 0, -0.8]) difference() {                         // nozzle bell
    cylinder(r1 = 0.8, r2 = 0.5, h = 0.85);
    translate([0, 0, -0.01]) cylinder(r1 = 0.7, r2 = 0.3, h = 0.6);
  }
  for (a = [0, 90, 180, 270]) rotate([0, 0, a])                  // fins
    hull() {
      translate([0.9, -0.06, 0]) cube([0.15, 0.12, 2]);
      translate([2.0, -0.06, -0.5]) cube([0.1, 0.12, 0.8]);
    }
}
