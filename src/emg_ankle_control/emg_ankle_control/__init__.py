"""EMG-driven musculoskeletal ankle controller (Shah, Fleming, Nalam, Huang)."""
