"""The `baltazar` model package (package.xml, the robot, the playground's SDFs and the
scenarios), installed with the code as the Python package `baltazar_models` so that
`package://baltazar/...` resolves wherever the project is installed. Data only: the one
module is the robot description, `baltazar_models.baltazar.make_baltazar`."""
