"""Pictures, all on Agg figures without pyplot."""
