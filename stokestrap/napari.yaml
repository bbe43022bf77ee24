name: stokestrap
display_name: stokestrap
contributions:
  commands:
    - id: stokestrap.get_reader
      python_name: stokestrap.napari_plugin:napari_get_reader
      title: Open microscopy stacks and stokestrap / bisolver HDF5 files
    - id: stokestrap.vesicle_widget
      python_name: stokestrap.napari_plugin:vesicle_widget
      title: Vesicles (detect / analyze)
  readers:
    - command: stokestrap.get_reader
      filename_patterns: ["*.tif", "*.tiff", "*.nd2", "*.czi", "*.lif", "*.h5", "*.hdf5"]
      accepts_directories: false
  widgets:
    - command: stokestrap.vesicle_widget
      display_name: Vesicles (detect / analyze)
      autogenerate: true
