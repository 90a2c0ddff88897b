"""Navigation: the INS the guidance flies on (:mod:`core.nav.ins`) and the accelerometer reading
flight IGM senses tau from (:mod:`core.nav.accelerometer`)."""
