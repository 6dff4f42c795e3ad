from cforce.cli import main

raise SystemExit(main())
