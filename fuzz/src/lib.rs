//! Fuzz targets over recoat's parsers (filled in by issue 11).
