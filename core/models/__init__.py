"""Physical models, one module each: atmosphere (US 1976), aerodynamics (Cd over Mach), gravity,
propulsion (the stage sequence), frames and orbital elements, and the counter-based random numbers
(rng) the sensors draw from."""
