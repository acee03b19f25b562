<?xml version='1.0' encoding='UTF-8'?>
<Agent format="gapbench.genotype/1" species="prey" name="standard-prey-20">
  <Chassis>
    <ChassisConnection row="5" column="5">
      <Brick size="16" orientation="Y">
        <ParentConnection peg="9"/>
        <SensorConnection peg="7">
          <Sensor type="IR" id="IR1" orientation="backward">
            <ParentConnection peg="6"/>
          </Sensor>
        </SensorConnection>
        <SensorConnection peg="16">
          <Sensor type="Brush" id="Brush1" orientation="forward">
            <ParentConnection peg="5"/>
          </Sensor>
        </SensorConnection>
      </Brick>
    </ChassisConnection>
    <ChassisConnection row="14" column="9">
      <Brick size="6" orientation="Y">
        <ParentConnection peg="2"/>
        <BrickConnection peg="6" orientation="Above">
          <Brick size="4" orientation="X">
            <ParentConnection peg="4"/>
          </Brick>
        </BrickConnection>
        <BrickConnection peg="3" orientation="Above">
          <Brick size="12" orientation="Y">
            <ParentConnection peg="3"/>
            <BrickConnection peg="10" orientation="Above">
              <Brick size="12" orientation="X">
                <ParentConnection peg="5"/>
              </Brick>
            </BrickConnection>
            <SensorConnection peg="11">
              <Sensor type="IR" id="IR2" orientation="forward">
                <ParentConnection peg="3"/>
              </Sensor>
            </SensorConnection>
            <SensorConnection peg="2">
              <Sensor type="Brush" id="Brush2" orientation="forward">
                <ParentConnection peg="6"/>
              </Sensor>
            </SensorConnection>
          </Brick>
        </BrickConnection>
        <BrickConnection peg="6" orientation="Above">
          <Brick size="16" orientation="X">
            <ParentConnection peg="11"/>
          </Brick>
        </BrickConnection>
        <BrickConnection peg="3" orientation="Above">
          <Brick size="12" orientation="X">
            <ParentConnection peg="7"/>
          </Brick>
        </BrickConnection>
        <BrickConnection peg="2" orientation="Above">
          <Brick size="12" orientation="Y">
            <ParentConnection peg="2"/>
            <BrickConnection peg="10" orientation="Above">
              <Brick size="4" orientation="Y">
                <ParentConnection peg="1"/>
              </Brick>
            </BrickConnection>
          </Brick>
        </BrickConnection>
      </Brick>
    </ChassisConnection>
    <ChassisConnection row="5" column="10">
      <Brick size="8" orientation="Y">
        <ParentConnection peg="1"/>
        <BrickConnection peg="7" orientation="Above">
          <Brick size="4" orientation="Y">
            <ParentConnection peg="2"/>
            <BrickConnection peg="2" orientation="Below">
              <Brick size="4" orientation="X">
                <ParentConnection peg="3"/>
                <BrickConnection peg="3" orientation="Above">
                  <Brick size="12" orientation="X">
                    <ParentConnection peg="6"/>
                    <BrickConnection peg="1" orientation="Above">
                      <Brick size="4" orientation="X">
                        <ParentConnection peg="2"/>
                      </Brick>
                    </BrickConnection>
                  </Brick>
                </BrickConnection>
                <BrickConnection peg="4" orientation="Above">
                  <Brick size="16" orientation="Y">
                    <ParentConnection peg="15"/>
                  </Brick>
                </BrickConnection>
              </Brick>
            </BrickConnection>
            <BrickConnection peg="4" orientation="Below">
              <Brick size="16" orientation="Y">
                <ParentConnection peg="5"/>
                <BrickConnection peg="7" orientation="Above">
                  <Brick size="4" orientation="X">
                    <ParentConnection peg="3"/>
                    <BrickConnection peg="3" orientation="Above">
                      <Brick size="8" orientation="Y">
                        <ParentConnection peg="5"/>
                      </Brick>
                    </BrickConnection>
                  </Brick>
                </BrickConnection>
              </Brick>
            </BrickConnection>
          </Brick>
        </BrickConnection>
        <BrickConnection peg="5" orientation="Above">
          <Brick size="4" orientation="X">
            <ParentConnection peg="1"/>
          </Brick>
        </BrickConnection>
      </Brick>
    </ChassisConnection>
    <ChassisConnection row="4" column="8">
      <Brick size="6" orientation="Y">
        <ParentConnection peg="4"/>
      </Brick>
    </ChassisConnection>
  </Chassis>
  <Controller>
    <Hidden name="H0" threshold="0.9160231007527999">
      <Input from="IR1" weight="-0.576197333214516"/>
      <Input from="IR2" weight="0.6354766793984927"/>
      <Input from="IR3" weight="0.6126510212243503"/>
      <Input from="IR4" weight="-1.216521699114816"/>
      <Input from="Brush1" weight="1.0345455450471008"/>
      <Input from="Brush2" weight="1.0341236859691865"/>
      <Input from="Brush3" weight="-0.02795286677151232"/>
      <Input from="Brush4" weight="0.5891448976082168"/>
      <Input from="Hall" weight="-0.880314462782374"/>
    </Hidden>
    <Hidden name="H1" threshold="0.7254758912254362">
      <Input from="IR1" weight="-1.2271807658856129"/>
      <Input from="IR2" weight="1.2142464537961741"/>
      <Input from="IR3" weight="-0.5408495010185188"/>
      <Input from="IR4" weight="0.26283483831792775"/>
      <Input from="Brush1" weight="1.58299089688839"/>
      <Input from="Brush2" weight="-0.042706841002052354"/>
      <Input from="Brush3" weight="1.5640669178099014"/>
      <Input from="Brush4" weight="-1.0045521982056296"/>
      <Input from="Hall" weight="1.631650214128066"/>
    </Hidden>
    <Hidden name="H2" threshold="0.4396317702056365">
      <Input from="IR1" weight="0.25058750751136305"/>
      <Input from="IR2" weight="1.0612412317351207"/>
      <Input from="IR3" weight="-0.07085990806026876"/>
      <Input from="IR4" weight="-1.2684410262393393"/>
      <Input from="Brush1" weight="0.20653378629362562"/>
      <Input from="Brush2" weight="-0.9015520747261503"/>
      <Input from="Brush3" weight="-0.19894314579216532"/>
      <Input from="Brush4" weight="-1.3390913081913753"/>
      <Input from="Hall" weight="-1.2929536851122734"/>
    </Hidden>
    <Hidden name="H3" threshold="-0.42990330788240705">
      <Input from="IR1" weight="0.6571330745635313"/>
      <Input from="IR2" weight="0.462938307125925"/>
      <Input from="IR3" weight="-0.17035695437678866"/>
      <Input from="IR4" weight="-0.824804115016605"/>
      <Input from="Brush1" weight="0.4351465021521759"/>
      <Input from="Brush2" weight="1.5543247156990811"/>
      <Input from="Brush3" weight="1.5756239175747648"/>
      <Input from="Brush4" weight="-1.9931490153929805"/>
      <Input from="Hall" weight="-0.8743583083940747"/>
    </Hidden>
    <Hidden name="H4" threshold="-0.1982750926454655">
      <Input from="IR1" weight="-0.3182968625497664"/>
      <Input from="IR2" weight="1.36836255118765"/>
      <Input from="IR3" weight="1.6690412790679603"/>
      <Input from="IR4" weight="-1.3437446348473654"/>
      <Input from="Brush1" weight="0.8192365235086108"/>
      <Input from="Brush2" weight="-0.2751200729727854"/>
      <Input from="Brush3" weight="0.9215997649033443"/>
      <Input from="Brush4" weight="-1.0190033405214058"/>
      <Input from="Hall" weight="0.9409095691739267"/>
    </Hidden>
    <Hidden name="H5" threshold="0.5156680549713228">
      <Input from="IR1" weight="-0.31850424721814674"/>
      <Input from="IR2" weight="-0.9713715344738079"/>
      <Input from="IR3" weight="1.402596413181994"/>
      <Input from="IR4" weight="0.16381068709914093"/>
      <Input from="Brush1" weight="-1.7907392855849142"/>
      <Input from="Brush2" weight="-0.5854053555148631"/>
      <Input from="Brush3" weight="-1.5618865182699686"/>
      <Input from="Brush4" weight="0.3411915719995071"/>
      <Input from="Hall" weight="0.24085665194561656"/>
    </Hidden>
    <Hidden name="H6" threshold="-0.9959645109293465">
      <Input from="IR1" weight="0.44569104015173044"/>
      <Input from="IR2" weight="1.385384837620796"/>
      <Input from="IR3" weight="-0.7664602909647016"/>
      <Input from="IR4" weight="-0.39048136724200333"/>
      <Input from="Brush1" weight="0.2321862298321129"/>
      <Input from="Brush2" weight="1.1586218472357768"/>
      <Input from="Brush3" weight="1.1617211319639962"/>
      <Input from="Brush4" weight="0.5686321268099257"/>
      <Input from="Hall" weight="-1.420827022485165"/>
    </Hidden>
    <Hidden name="H7" threshold="0.24786803387075773">
      <Input from="IR1" weight="0.792712015922354"/>
      <Input from="IR2" weight="0.37986032487042065"/>
      <Input from="IR3" weight="0.12330256821413421"/>
      <Input from="IR4" weight="-0.2351142844883527"/>
      <Input from="Brush1" weight="0.5565047972007897"/>
      <Input from="Brush2" weight="0.926430368097614"/>
      <Input from="Brush3" weight="-0.5536323971882773"/>
      <Input from="Brush4" weight="0.8072606056585898"/>
      <Input from="Hall" weight="0.9514727697720708"/>
    </Hidden>
    <Hidden name="H8" threshold="-0.8118476377337407">
      <Input from="IR1" weight="1.615910733859498"/>
      <Input from="IR2" weight="1.5773566668460934"/>
      <Input from="IR3" weight="-0.6728587995981323"/>
      <Input from="IR4" weight="1.1943892503426072"/>
      <Input from="Brush1" weight="-0.6893955297919518"/>
      <Input from="Brush2" weight="0.775686000634964"/>
      <Input from="Brush3" weight="-1.5250879292934596"/>
      <Input from="Brush4" weight="0.5814851568117247"/>
      <Input from="Hall" weight="-1.7246320432548221"/>
    </Hidden>
    <Output name="left" lowerThreshold="-0.906302783180648" upperThreshold="0.9478097925010873">
      <Input from="H0" weight="-0.9814698763723402"/>
      <Input from="H1" weight="-0.2708032856331992"/>
      <Input from="H2" weight="0.22271516020881776"/>
      <Input from="H3" weight="0.9773566686320518"/>
      <Input from="H4" weight="1.345457967308389"/>
      <Input from="H5" weight="-0.5851526736471375"/>
      <Input from="H6" weight="-0.5952350243904294"/>
      <Input from="H7" weight="-0.5187854861093526"/>
      <Input from="H8" weight="-0.5073251109928969"/>
    </Output>
    <Output name="right" lowerThreshold="-0.8831706787215856" upperThreshold="-0.8255884902650334">
      <Input from="H0" weight="-1.9222412990512034"/>
      <Input from="H1" weight="1.808189053805827"/>
      <Input from="H2" weight="0.16560156096853484"/>
      <Input from="H3" weight="0.22087246836642915"/>
      <Input from="H4" weight="-0.6755538306481816"/>
      <Input from="H5" weight="-0.974429581597458"/>
      <Input from="H6" weight="1.1689738929331885"/>
      <Input from="H7" weight="1.0222431280166293"/>
      <Input from="H8" weight="0.5234343978857923"/>
    </Output>
  </Controller>
</Agent>
