"""marine_cas_env package."""
