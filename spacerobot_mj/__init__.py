"""spacerobot-mj."""
