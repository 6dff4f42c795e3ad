from safe_brachistochrone.cli import main

raise SystemExit(main())
