<?xml version='1.0' encoding='UTF-8'?>
<Agent format="gapbench.genotype/1" species="predator" name="example">
  <Chassis>
    <ChassisConnection row="9" column="4">
      <Brick size="12" orientation="Y">
        <ParentConnection peg="6"/>
        <BrickConnection peg="10" orientation="Above">
          <Brick size="8" orientation="Y">
            <ParentConnection peg="3"/>
          </Brick>
        </BrickConnection>
        <BrickConnection peg="1" orientation="Above">
          <Brick size="4" orientation="Y">
            <ParentConnection peg="1"/>
            <SensorConnection peg="2">
              <Sensor type="Brush" id="Brush2" orientation="forward">
                <ParentConnection peg="4"/>
              </Sensor>
            </SensorConnection>
          </Brick>
        </BrickConnection>
      </Brick>
    </ChassisConnection>
    <ChassisConnection row="11" column="11">
      <Brick size="12" orientation="X">
        <ParentConnection peg="1"/>
        <BrickConnection peg="5" orientation="Above">
          <Brick size="16" orientation="Y">
            <ParentConnection peg="1"/>
          </Brick>
        </BrickConnection>
        <BrickConnection peg="6" orientation="Above">
          <Brick size="12" orientation="Y">
            <ParentConnection peg="3"/>
          </Brick>
        </BrickConnection>
        <SensorConnection peg="9">
          <Sensor type="IR" id="IR1" orientation="forward">
            <ParentConnection peg="5"/>
          </Sensor>
        </SensorConnection>
      </Brick>
    </ChassisConnection>
    <ChassisConnection row="4" column="11">
      <Brick size="16" orientation="X">
        <ParentConnection peg="11"/>
        <SensorConnection peg="6">
          <Sensor type="IR" id="IR2" orientation="backward">
            <ParentConnection peg="2"/>
          </Sensor>
        </SensorConnection>
      </Brick>
    </ChassisConnection>
    <ChassisConnection row="10" column="8">
      <Brick size="16" orientation="X">
        <ParentConnection peg="13"/>
        <BrickConnection peg="3" orientation="Above">
          <Brick size="12" orientation="X">
            <ParentConnection peg="3"/>
          </Brick>
        </BrickConnection>
        <SensorConnection peg="12">
          <Sensor type="Brush" id="Brush1" orientation="forward">
            <ParentConnection peg="6"/>
          </Sensor>
        </SensorConnection>
      </Brick>
    </ChassisConnection>
  </Chassis>
  <Controller>
    <Hidden name="H0" threshold="0.26">
      <Input from="IR1" weight="-1.56"/>
      <Input from="IR2" weight="-1.58"/>
      <Input from="IR3" weight="0.55"/>
      <Input from="IR4" weight="1.71"/>
      <Input from="Brush1" weight="1.51"/>
      <Input from="Brush2" weight="-1.03"/>
      <Input from="Brush3" weight="-1.33"/>
      <Input from="Brush4" weight="-0.32"/>
      <Input from="Hall" weight="-0.83"/>
    </Hidden>
    <Hidden name="H1" threshold="0.92">
      <Input from="IR1" weight="-1.59"/>
      <Input from="IR2" weight="-0.75"/>
      <Input from="IR3" weight="0.44"/>
      <Input from="IR4" weight="-0.01"/>
      <Input from="Brush1" weight="-0.42"/>
      <Input from="Brush2" weight="1.2"/>
      <Input from="Brush3" weight="-1.13"/>
      <Input from="Brush4" weight="1.54"/>
      <Input from="Hall" weight="-0.53"/>
    </Hidden>
    <Hidden name="H2" threshold="0.35">
      <Input from="IR1" weight="1.82"/>
      <Input from="IR2" weight="0.57"/>
      <Input from="IR3" weight="0.74"/>
      <Input from="IR4" weight="0.32"/>
      <Input from="Brush1" weight="1.48"/>
      <Input from="Brush2" weight="0.61"/>
      <Input from="Brush3" weight="-1.24"/>
      <Input from="Brush4" weight="0.15"/>
      <Input from="Hall" weight="1.62"/>
    </Hidden>
    <Hidden name="H3" threshold="-0.2">
      <Input from="IR1" weight="-1.16"/>
      <Input from="IR2" weight="-0.74"/>
      <Input from="IR3" weight="-1.03"/>
      <Input from="IR4" weight="0.06"/>
      <Input from="Brush1" weight="-0.11"/>
      <Input from="Brush2" weight="-0.74"/>
      <Input from="Brush3" weight="-1.41"/>
      <Input from="Brush4" weight="1.68"/>
      <Input from="Hall" weight="-1.46"/>
    </Hidden>
    <Hidden name="H4" threshold="0.3">
      <Input from="IR1" weight="-0.55"/>
      <Input from="IR2" weight="-0.52"/>
      <Input from="IR3" weight="-1.72"/>
      <Input from="IR4" weight="1.06"/>
      <Input from="Brush1" weight="0.53"/>
      <Input from="Brush2" weight="0.34"/>
      <Input from="Brush3" weight="1.32"/>
      <Input from="Brush4" weight="0.44"/>
      <Input from="Hall" weight="1.9"/>
    </Hidden>
    <Hidden name="H5" threshold="-0.91">
      <Input from="IR1" weight="-1.44"/>
      <Input from="IR2" weight="1.85"/>
      <Input from="IR3" weight="-0.76"/>
      <Input from="IR4" weight="1.84"/>
      <Input from="Brush1" weight="-0.46"/>
      <Input from="Brush2" weight="-1.68"/>
      <Input from="Brush3" weight="-1.95"/>
      <Input from="Brush4" weight="-0.81"/>
      <Input from="Hall" weight="0.9"/>
    </Hidden>
    <Hidden name="H6" threshold="-0.99">
      <Input from="IR1" weight="-0.58"/>
      <Input from="IR2" weight="1.89"/>
      <Input from="IR3" weight="-1.69"/>
      <Input from="IR4" weight="-1.42"/>
      <Input from="Brush1" weight="1.42"/>
      <Input from="Brush2" weight="-0.46"/>
      <Input from="Brush3" weight="0.07"/>
      <Input from="Brush4" weight="0.78"/>
      <Input from="Hall" weight="0.82"/>
    </Hidden>
    <Hidden name="H7" threshold="0.72">
      <Input from="IR1" weight="0.62"/>
      <Input from="IR2" weight="-1.99"/>
      <Input from="IR3" weight="1.62"/>
      <Input from="IR4" weight="-1.57"/>
      <Input from="Brush1" weight="0.31"/>
      <Input from="Brush2" weight="-1.67"/>
      <Input from="Brush3" weight="-0.41"/>
      <Input from="Brush4" weight="0.03"/>
      <Input from="Hall" weight="-1.31"/>
    </Hidden>
    <Hidden name="H8" threshold="-0.84">
      <Input from="IR1" weight="1.31"/>
      <Input from="IR2" weight="-1.66"/>
      <Input from="IR3" weight="1.38"/>
      <Input from="IR4" weight="0.97"/>
      <Input from="Brush1" weight="-0.06"/>
      <Input from="Brush2" weight="1.41"/>
      <Input from="Brush3" weight="1.22"/>
      <Input from="Brush4" weight="-0.9"/>
      <Input from="Hall" weight="-1.09"/>
    </Hidden>
    <Output name="left" lowerThreshold="-0.95" upperThreshold="0.82">
      <Input from="H0" weight="1.46"/>
      <Input from="H1" weight="0.32"/>
      <Input from="H2" weight="0.43"/>
      <Input from="H3" weight="0.98"/>
      <Input from="H4" weight="-1.73"/>
      <Input from="H5" weight="1.04"/>
      <Input from="H6" weight="-0.61"/>
      <Input from="H7" weight="0.08"/>
      <Input from="H8" weight="-0.66"/>
    </Output>
    <Output name="right" lowerThreshold="-0.85" upperThreshold="0.64">
      <Input from="H0" weight="0.37"/>
      <Input from="H1" weight="1.65"/>
      <Input from="H2" weight="-0.55"/>
      <Input from="H3" weight="-0.78"/>
      <Input from="H4" weight="1.7"/>
      <Input from="H5" weight="1.73"/>
      <Input from="H6" weight="-0.33"/>
      <Input from="H7" weight="0.88"/>
      <Input from="H8" weight="-0.15"/>
    </Output>
  </Controller>
</Agent>
