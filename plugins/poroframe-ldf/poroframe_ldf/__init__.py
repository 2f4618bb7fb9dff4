"""poroframe-ldf: the in-vivo laser-Doppler recordings as a poroframe plugin."""
