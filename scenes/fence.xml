<scene version="3.0.0">
    <!-- Thin emissive bars (a fence) at depth 2 in front of a photo background at depth 5.
         Vertical bars are 0.012-0.03 wide (4-10 px at 512 px), two horizontal rails. -->
    <default name="texdir" value="."/>
    <integrator type="path">
        <integer name="max_depth" value="1"/>
    </integrator>

    <shape type="rectangle" id="bar0">
        <transform name="to_world"><scale x="0.006" y="1.2"/><rotate y="1" angle="180"/><translate x="-0.5" z="2"/></transform>
        <emitter type="area"><rgb name="radiance" value="0.9, 0.85, 0.2"/></emitter>
    </shape>
    <shape type="rectangle" id="bar1">
        <transform name="to_world"><scale x="0.01" y="1.2"/><rotate y="1" angle="180"/><translate x="-0.25" z="2"/></transform>
        <emitter type="area"><rgb name="radiance" value="0.1, 0.8, 0.9"/></emitter>
    </shape>
    <shape type="rectangle" id="bar2">
        <transform name="to_world"><scale x="0.015" y="1.2"/><rotate y="1" angle="180"/><translate x="0.0" z="2"/></transform>
        <emitter type="area"><rgb name="radiance" value="0.95, 0.3, 0.3"/></emitter>
    </shape>
    <shape type="rectangle" id="bar3">
        <transform name="to_world"><scale x="0.008" y="1.2"/><rotate y="1" angle="180"/><translate x="0.25" z="2"/></transform>
        <emitter type="area"><rgb name="radiance" value="0.9, 0.9, 0.9"/></emitter>
    </shape>
    <shape type="rectangle" id="bar4">
        <transform name="to_world"><scale x="0.012" y="1.2"/><rotate y="1" angle="180"/><translate x="0.5" z="2"/></transform>
        <emitter type="area"><rgb name="radiance" value="0.2, 0.9, 0.3"/></emitter>
    </shape>
    <shape type="rectangle" id="rail0">
        <transform name="to_world"><scale x="1.2" y="0.008"/><rotate y="1" angle="180"/><translate y="0.3" z="1.99"/></transform>
        <emitter type="area"><rgb name="radiance" value="0.8, 0.5, 0.1"/></emitter>
    </shape>
    <shape type="rectangle" id="rail1">
        <transform name="to_world"><scale x="1.2" y="0.012"/><rotate y="1" angle="180"/><translate y="-0.35" z="1.99"/></transform>
        <emitter type="area"><rgb name="radiance" value="0.6, 0.3, 0.9"/></emitter>
    </shape>

    <shape type="rectangle" id="background">
        <transform name="to_world"><scale x="2.6" y="2.6"/><rotate y="1" angle="180"/><translate z="5"/></transform>
        <emitter type="area">
            <texture type="bitmap" name="radiance"><string name="filename" value="$texdir/astronaut.png"/></texture>
        </emitter>
    </shape>
</scene>
