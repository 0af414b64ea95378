"""Hand models (hand.toml), their kinematics and the assets generated from them."""
