// A thin-walled room after Schaefer & Warren 2004: a 10 x 8 x 3 box with walls,
// floor and ceiling 0.02 thick (far thinner than a cell at --resolution 256,
// where a cell is about 0.04), one inner partition wall with a doorway.
wt = 0.02;
L = 10; W = 8; H = 3;
union() {
  difference() {
    cube([L, W, H]);
    translate([wt, wt, wt]) cube([L - 2 * wt, W - 2 * wt, H - 2 * wt]);
  }
  difference() {
    translate([6, 0, 0]) cube([wt, W, H]);
    translate([6 - 1, 3, wt]) cube([2, 1.2, 2.2]);
  }
}
