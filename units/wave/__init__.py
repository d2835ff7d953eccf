"""ShipMotion: sea state -> ship heave, roll and pitch at the ship's reference point, MRU sensor."""
