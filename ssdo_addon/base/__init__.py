"""What every stage leans on: memory budgets, worker pools, error metrics."""
