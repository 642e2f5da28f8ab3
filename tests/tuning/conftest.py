"""The tuning tests run armctl tune and armctl sweep as scripts do (each
sets up its own private namespaces, nested inside make test's), and trials
directly where a test needs the namespace it runs in."""
