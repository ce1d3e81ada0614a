"""The sample surfaces shipped with paratrace: one TOML file each (DESIGN.md, "Surface files")."""
