// Torus, major radius 1, minor radius 0.35: genus 1.
rotate_extrude($fn = 96) translate([1, 0, 0]) circle(r = 0.35, $fn = 48);
