"""Render a tamp run's .xdmf with ParaView, off screen: the contacts as lines coloured by normal
force (N) over the particles as points, and print each grid's cell count.

usage: xvfb-run -a pvbatch tools/xdmf_view.py RUN.xdmf OUT.png

Debian's paraview, python3-paraview and xvfb. It checks that ParaView's XDMF reader reads the
file's grids (particles: one point cell per sphere; contacts: one line per stored contact, no
grid when there are none) and gives a picture to look at; tools/force_slab.py draws the
figures to read.
"""
import os
import sys

from paraview import simple as pv


def main(xdmf, png):
    # ParaView's "XDMF Reader": its Xdmf3 readers (5.11) read no points from X_Y_Z geometry.
    reader = pv.XDMFReader(FileNames=[os.path.abspath(xdmf)])
    reader.UpdatePipeline()
    data = pv.servermanager.Fetch(reader)
    # One grid (no contacts) reads as a plain data set, two as named blocks.
    if data.IsA("vtkMultiBlockDataSet"):
        grids = {data.GetMetaData(b).Get(data.NAME()): data.GetBlock(b)
                 for b in range(data.GetNumberOfBlocks()) if data.GetBlock(b) is not None}
        source = {name: pv.ExtractBlock(Input=reader, Selectors=[f"/Root/{name}"])
                  for name in grids}
    else:
        grids, source = {"particles": data}, {"particles": reader}
    view = pv.CreateView("RenderView")
    view.ViewSize = [1200, 1000]
    for name in grids:
        shown = pv.Show(source[name], view)
        if name == "contacts":
            shown.SetRepresentationType("Surface")
            shown.LineWidth = 2.0
            pv.ColorBy(shown, ("CELLS", "normal_force"))
            shown.RescaleTransferFunctionToDataRange(True, False)
            shown.SetScalarBarVisibility(view, True)
            pv.GetScalarBar(pv.GetColorTransferFunction("normal_force"), view).Title = \
                "normal force (N)"
        else:
            shown.SetRepresentationType("Points")
            shown.PointSize = 2.0
            shown.ColorArrayName = ["POINTS", ""]
            shown.AmbientColor = shown.DiffuseColor = [0.6, 0.6, 0.6]
    view.ResetCamera()
    pv.SaveScreenshot(png, view, ImageResolution=[1200, 1000])
    print(" ".join(f"{name}={grids[name].GetNumberOfCells() if name in grids else 0}"
                   for name in ("particles", "contacts")))


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: pvbatch tools/xdmf_view.py RUN.xdmf OUT.png")
    main(sys.argv[1], sys.argv[2])
