"""Pictures of scenarios, scenario trees and episodes (matplotlib, Agg backend)."""
